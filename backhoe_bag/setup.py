from setuptools import find_packages, setup

package_name = 'backhoe_bag'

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
    description='Record the backhoe suite to MCAP bags; info and reindex.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'record = backhoe_bag.record:main',
            'info = backhoe_bag.cli:info_main',
            'reindex = backhoe_bag.cli:reindex_main',
            'replay = backhoe_bag.replay:main',
            'plot = backhoe_bag.plot:main',
            'metrics = backhoe_bag.metrics:main',
        ],
    },
)
