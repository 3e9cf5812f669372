"""
Physics check of plans in MuJoCo (SPEC 15): the only package that imports ``mujoco``.

``model`` builds the sagittal robot of ``urdf/biped_sagittal.urdf`` on a planar floating base
with the terrain of a plan, ``inverse`` gives the exact ZMP of a planned motion by inverse
dynamics, ``simulate`` plays a plan with position servos and reports falls, tracking, slip,
centre of pressure and torques (``biped_gait simulate``).
"""
