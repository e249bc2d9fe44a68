"""ament_python package rbfntsm_controller (built with colcon, see scripts/setup.sh)."""
import glob
import os

from setuptools import Extension, find_packages, setup

package_name = 'rbfntsm_controller'
HERE = os.path.dirname(os.path.abspath(__file__))
# The YAML configs are shared by the whole repo and live at <repo>/config;
# they are installed, sub-folders kept, into share/rbfntsm_controller/config.
# colcon runs setup.py from this directory (or, with --symlink-install, from
# build/rbfntsm_controller, at the same depth), so a relative path reaches them.
CONFIG_DIR = os.path.join(HERE, '..', '..', '..', 'config')


def config_data_files():
    by_dir = {}
    for path in sorted(glob.glob(os.path.join(CONFIG_DIR, '**', '*.yaml'), recursive=True)):
        sub = os.path.relpath(os.path.dirname(path), CONFIG_DIR)
        dest = os.path.normpath(os.path.join('share', package_name, 'config', sub))
        by_dir.setdefault(dest, []).append(os.path.relpath(path, HERE))
    by_dir.setdefault(os.path.join('share', package_name, 'config'), [])
    return sorted(by_dir.items())


# libm's exp and pow over arrays (laws/portable.py, which falls back to Python loops
# without it): nothing that could change a result, no contraction, no vectorisation.
LIBM = Extension(
    package_name + '.laws._libm', [package_name + '/laws/_libm.c'], libraries=['m'],
    extra_compile_args=['-O2', '-ffp-contract=off', '-fno-fast-math', '-fno-tree-vectorize'])


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=[package_name, package_name + '.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        *config_data_files(),
    ],
    ext_modules=[LIBM],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='rbfntsm maintainers',
    maintainer_email='rbfntsm@example.org',
    description='Model-free RBFNN-HOMS nonsingular terminal sliding-mode torque control',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'controller_node = rbfntsm_controller.nodes.controller_node:main',
            'reference_node = rbfntsm_controller.nodes.reference_node:main',
            'recorder_node = rbfntsm_controller.nodes.recorder_node:main',
            'send_trajectory = rbfntsm_controller.nodes.send_trajectory:main',
            'bag_player = rbfntsm_controller.nodes.bag_player:main',
            'rbfntsm-report = rbfntsm_controller.cli.rbfntsm_report:main',
            'rbfntsm-replay = rbfntsm_controller.cli.rbfntsm_replay:main',
            'rbfntsm-bag-reindex = rbfntsm_controller.cli.rbfntsm_bag_reindex:main',
        ],
    },
)
