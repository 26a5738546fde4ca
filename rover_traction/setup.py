"""Build script of the ``rover_traction`` ament_python package."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'rover_traction'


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
    description='Traction controllers, closed-loop simulators and their evaluation for rocker-bogie rovers (ROS-free).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'rover-eval = rover_traction.evaluation:main',
            'estimator-check = rover_traction.estimator_check:main',
        ],
    },
)
