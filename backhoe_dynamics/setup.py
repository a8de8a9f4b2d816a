from setuptools import find_packages, setup

package_name = 'backhoe_dynamics'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['params/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/params',
         ['backhoe_dynamics/params/jd47.yaml', 'backhoe_dynamics/params/bobcat435.yaml',
          'backhoe_dynamics/params/soils.yaml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Backhoe lab',
    maintainer_email='backhoe-lab@example.org',
    description='Lagrangian model, hydraulic cylinders and soil of the backhoe.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'dynamics_sim = backhoe_dynamics.node:main',
        ],
    },
)
