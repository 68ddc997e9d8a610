import glob

from setuptools import find_namespace_packages, setup

package_name = 'jlo_hw'

setup(
    name=package_name,
    version='0.1.0',
    # the data folders (config/ ...) are packages of their own (they hold no .py), so they are
    # listed and their files installed with them
    packages=find_namespace_packages(include=[package_name, package_name + '.*'], exclude=['*.__pycache__']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/jlo_hw']),
        ('share/jlo_hw', ['package.xml']),
        ('share/jlo_hw/config', sorted(glob.glob('jlo_hw/config/*'))),
        ('share/jlo_hw/plc', sorted(glob.glob('jlo_hw/plc/*'))),
        ('share/jlo_hw/launch', sorted(glob.glob('launch/*.launch.xml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    include_package_data=True,
    package_data={package_name: ['py.typed'], 'jlo_hw.config': ['*'], 'jlo_hw.plc': ['*']},
    maintainer='JLO stack developers',
    maintainer_email='jlo@example.org',
    description=('The JLO on hardware: the ADS bridge to a TwinCAT 3 PLC, the PLC template (Structured Text) '
                 'and a PLC emulator that speaks real ADS.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'ads_bridge = jlo_hw.bridge_main:main',
            'plc_emulator = jlo_hw.emulator_main:main',
        ],
    },
)
