"""Build script of the ``rover_nodes`` ament_python package."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'rover_nodes'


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
    description='The ROS 2 nodes of the rocker-bogie rover suite: terrain server, simulator, traction controller, posture and force estimators, and the stack that runs them.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'terrain_server = rover_nodes.terrain_server_node:main',
            'force_estimator = rover_nodes.force_estimator_node:main',
            'sim = rover_nodes.sim_node:main',
            'posture_estimator = rover_nodes.posture_estimator_node:main',
            'traction_controller = rover_nodes.traction_controller_node:main',
            'stack = rover_nodes.stack:main',
            'bag = rover_nodes.bag_node:main',
        ],
    },
)
