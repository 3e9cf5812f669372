"""Setup script of biped_gait_planner (ament_python layout)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'biped_gait_planner'

setup(
    name=package_name,
    version='0.2.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench', 'harness', 'harness.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.json')),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
        ('share/' + package_name + '/urdf', glob('urdf/*.urdf')),
        ('share/' + package_name + '/rviz', glob('rviz/*.rviz')),
    ],
    package_data={package_name: ['config/*.yaml']},
    install_requires=['setuptools', 'numpy', 'scipy', 'numba', 'PyYAML', 'rosbags'],
    zip_safe=True,
    maintainer='biped_gait_planner developers',
    maintainer_email='biped-gait-planner@example.com',
    description='Cubic-spline walking patterns for a biped robot (Thant & Aye, after Huang 2001).',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'gait_planner = biped_gait_planner.ros.node:main',
            'biped_gait = biped_gait_planner.cli.main:main',
        ],
    },
)
