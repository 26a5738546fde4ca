"""Build script of the ``rover_sim_node`` ament_python package."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'rover_sim_node'


def _share_files(folder, pattern):
    """Return a data_files entry for the files of ``folder`` matching ``pattern``, if any."""
    here = os.path.dirname(os.path.abspath(__file__))
    files = sorted(
        os.path.relpath(path, here)
        for path in glob(os.path.join(here, folder, pattern))
        if os.path.isfile(path)
    )
    return [(os.path.join('share', package_name, folder), files)] if files else []


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        *_share_files('config', '*.yaml'),
        *_share_files('launch', '*.py'),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Rover team',
    maintainer_email='rover-team@example.com',
    description='ROS 2 nodes for a simulated rocker-bogie rover.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'terrain_server = rover_sim_node.terrain_server:main',
            'force_estimator = rover_sim_node.force_estimator:main',
            'sim = rover_sim_node.sim:main',
            'posture_estimator = rover_sim_node.posture_estimator:main',
            'stack = rover_sim_node.stack:main',
        ],
    },
)
