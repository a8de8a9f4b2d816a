from setuptools import find_packages, setup

package_name = 'backhoe_kinematics'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['params/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/params',
         ['backhoe_kinematics/params/jd47.yaml', 'backhoe_kinematics/params/bobcat435.yaml']),
        ('share/' + package_name + '/urdf', ['urdf/jd47.urdf', 'urdf/bobcat435.urdf']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Backhoe lab',
    maintainer_email='backhoe-lab@example.org',
    description='Backhoe linkage, kinematics and statics, and the cylinder-sensor node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'cylinder_to_joint = backhoe_kinematics.node:main',
        ],
    },
)
