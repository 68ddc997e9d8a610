from setuptools import find_packages, setup

package_name = 'jlo_ident'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'tests']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/jlo_ident']),
        ('share/jlo_ident', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    include_package_data=True,
    package_data={package_name: ['py.typed']},
    maintainer='JLO stack developers',
    maintainer_email='jlo@example.org',
    description='Identification of the JLO motor, stiffness and friction models from recorded bags.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'excite = jlo_ident.entry_points:excite',
            'identify = jlo_ident.entry_points:identify',
        ],
    },
)
