from setuptools import find_packages, setup

package_name = 'jlo_device'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'tests']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/jlo_device']),
        ('share/jlo_device', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    include_package_data=True,
    package_data={package_name: ['py.typed']},
    maintainer='JLO stack developers',
    maintainer_email='jlo@example.org',
    description=('The device shell shared by the simulated plant and the ADS bridge: drive supervision, '
                 'command arbitration, services, realtime pacing, status and diagnostics.'),
    license='Apache-2.0',
)
