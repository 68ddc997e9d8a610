import glob

from setuptools import find_namespace_packages, setup

package_name = 'jlo_sim'

setup(
    name=package_name,
    version='0.1.0',
    # the data folders (config/ ...) are packages of their own (they hold no .py), so they are
    # listed and their files installed with them
    packages=find_namespace_packages(include=[package_name, package_name + '.*'], exclude=['*.__pycache__']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/jlo_sim']),
        ('share/jlo_sim', ['package.xml']),
        ('share/jlo_sim/config', sorted(glob.glob('jlo_sim/config/*'))),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    include_package_data=True,
    package_data={package_name: ['py.typed'], 'jlo_sim.config': ['*']},
    maintainer='JLO stack developers',
    maintainer_email='jlo@example.org',
    description='The JLO ankle exoskeleton plant: pure physics core and its ROS 2 node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'plant = jlo_sim.plant_main:main'
        ],
    },
)
