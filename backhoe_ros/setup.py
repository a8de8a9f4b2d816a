from setuptools import find_packages, setup

package_name = 'backhoe_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Backhoe lab',
    maintainer_email='backhoe-lab@example.org',
    description="The suite's shared ROS plumbing: node start and stop, queues, diagnostics, "
                'parameters, CDR.',
    license='Apache-2.0',
)
