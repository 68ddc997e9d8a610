
from setuptools import find_packages, setup

package_name = 'jlo_msgs_py'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'tests']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/jlo_msgs_py']),
        ('share/jlo_msgs_py', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    include_package_data=True,
    package_data={package_name: ['py.typed', 'fastdds_profiles.xml']},
    maintainer='JLO stack developers',
    maintainer_email='jlo@example.org',
    description=('Topic contract of the JLO stack: names, QoS, message <-> numpy helpers, parameter loading, '
                 'bag I/O and the ros2 front.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'ros2 = jlo_msgs_py.cli.main:main',
            'foxglove_bridge = jlo_msgs_py.foxglove.main:main',
        ],
        # Where the real ros2cli is installed: `ros2 bag` and `ros2 launch` from this package unless
        # rosbag2 / ros2launch provide them (jlo_msgs_py.cli.extensions).
        'ros2cli.command': [
            'bag = jlo_msgs_py.cli.extensions:BagCommand',
            'launch = jlo_msgs_py.cli.extensions:LaunchCommand',
        ],
        'ros2cli.extension_point': [
            'jlo_msgs_py.bag.verb = jlo_msgs_py.cli.extensions:BagVerb',
        ],
        'jlo_msgs_py.bag.verb': [
            'record = jlo_msgs_py.cli.extensions:RecordVerb',
            'play = jlo_msgs_py.cli.extensions:PlayVerb',
            'info = jlo_msgs_py.cli.extensions:InfoVerb',
            'reindex = jlo_msgs_py.cli.extensions:ReindexVerb',
        ],
    },
)
