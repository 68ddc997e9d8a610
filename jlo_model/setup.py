from setuptools import find_packages, setup

package_name = 'jlo_model'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'tests']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/jlo_model']),
        ('share/jlo_model', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    include_package_data=True,
    package_data={package_name: ['py.typed']},
    maintainer='JLO stack developers',
    maintainer_email='jlo@example.org',
    description=('The JLO model: equations and nominal parameters shared by the simulator, the controllers '
                 'and the identification (no ROS, no simulator).'),
    license='Apache-2.0',
)
