"""
Write ``paper_schedule_walks.npz``: walks of the paper's contact schedule, for a regression test.

Run from a checkout of the code before ``timing.contact_overlap_s`` existed (d459126), with its
root as the first argument and the output file as the second::

    git worktree add /tmp/orig d459126
    cd /tmp/orig && python test/data/make_paper_schedule_walks.py /tmp/orig OUT.npz

``test/test_contact_overlap.py`` checks that ``timing.contact_overlap_s:=0`` plans these
walks again, sample for sample. The 3D walk keeps only its feet: its hip and joints depend on
the robot's model, which later releases change (hip yaw).
"""

import sys

from biped_gait_planner.core.params import load_params
from biped_gait_planner.core.planner import plan_walk
import numpy as np

#: name -> parameter overrides of config/table1.yaml.
CASES = {'sagittal': ['walk.lateral:=false'],
         'sagittal_stairs': ['walk.lateral:=false', 'terrain.type:=stairs', 'walk.num_steps:=4'],
         'sagittal_method2': ['walk.lateral:=false', 'walk.method:=2'],
         'lateral': ['walk.lateral:=true']}
#: Sample spacing of the stored walks (s).
SPACING_S = 0.02


def main(root: str, out_file: str) -> None:
    """Plan every case of :data:`CASES` and write its samples to ``out_file``."""
    out = {}
    for name, overrides in CASES.items():
        plan = plan_walk(load_params(root + '/config/table1.yaml', overrides))
        t = np.arange(0.0, plan.duration_s, SPACING_S)
        s = plan.sample(t)
        out[name + '_t'] = t
        if name == 'lateral':
            feet = [i for i, c in enumerate(plan.channels) if 'ankle' in c or 'foot' in c]
            out[name + '_position'] = s.position[:, feet]
            out[name + '_velocity'] = s.velocity[:, feet]
            out[name + '_channels'] = np.array([plan.channels[i] for i in feet])
            continue
        out[name + '_position'] = s.position
        out[name + '_velocity'] = s.velocity
        out[name + '_acceleration'] = s.acceleration
        out[name + '_joint_position'] = s.joint_position
        out[name + '_zmp_x_m'] = s.zmp_x_m
        out[name + '_channels'] = np.array(plan.channels)
    np.savez_compressed(out_file, **out)


if __name__ == '__main__':
    main(sys.argv[1], sys.argv[2])
