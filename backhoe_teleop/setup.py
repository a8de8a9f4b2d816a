from glob import glob

from setuptools import find_packages, setup

package_name = 'backhoe_teleop'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['params/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/params', glob('backhoe_teleop/params/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Backhoe lab',
    maintainer_email='backhoe-lab@example.org',
    description='Haptic teleoperation of the backhoe: teleop and haptic_player.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'teleop = backhoe_teleop.node:main',
            'link = backhoe_teleop.link_node:main',
            'haptic_player = backhoe_teleop.player:main',
        ],
    },
)
