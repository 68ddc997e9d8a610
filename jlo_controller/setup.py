import glob

from setuptools import find_namespace_packages, setup

package_name = 'jlo_controller'

setup(
    name=package_name,
    version='0.1.0',
    # the data folders (config/ ...) are packages of their own (they hold no .py), so they are
    # listed and their files installed with them
    packages=find_namespace_packages(include=[package_name, package_name + '.*'], exclude=['*.__pycache__']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/jlo_controller']),
        ('share/jlo_controller', ['package.xml']),
        ('share/jlo_controller/config',
         sorted(glob.glob('jlo_controller/config/*.yaml') + glob.glob('jlo_controller/config/*.csv'))),
        ('share/jlo_controller/launch', sorted(glob.glob('launch/*.launch.xml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    include_package_data=True,
    package_data={package_name: ['py.typed'], 'jlo_controller.config': ['*.yaml', '*.csv'],
                  'jlo_controller.experiments.scenarios': ['*.yaml']},
    maintainer='JLO stack developers',
    maintainer_email='jlo@example.org',
    description='Torque references, PD*, feedback linearization and live controller switching for the JLO.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'experiment = jlo_controller.entry_points:experiment',
            'reference = jlo_controller.entry_points:reference',
            'phase_estimator = jlo_controller.entry_points:phase_estimator',
            'pd_star = jlo_controller.entry_points:pd_star',
            'feedback_linearizing = jlo_controller.entry_points:feedback_linearizing',
            'pd_star_ilc = jlo_controller.entry_points:pd_star_ilc',
            'fl_ilc = jlo_controller.entry_points:fl_ilc',
            'preview = jlo_controller.entry_points:preview',
            'controller = jlo_controller.entry_points:controller',
            'manager = jlo_controller.entry_points:manager',
            'switch = jlo_controller.entry_points:switch',
        ],
        # Controller cores; a user's package registers its own under the same group.
        'jlo_controller.controllers': [
            'pd_star = jlo_controller.core.pd_star:PDStar',
            'feedback_linearizing = jlo_controller.core.feedback_linearizing:FeedbackLinearizing',
            'preview = jlo_controller.core.preview:Preview',
            'pd_star_ilc = jlo_controller.core.ilc_controllers:PDStarILC',
            'fl_ilc = jlo_controller.core.ilc_controllers:FLILC',
        ],
    },
)
