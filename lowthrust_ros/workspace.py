"""
The colcon workspace the node was installed from, and the command that builds both packages.

The repository is the package lowthrust_ros (its root holds package.xml) with the package
lowthrust_interfaces in a subfolder. colcon's crawl stops at the first package.xml it meets,
so a plain `colcon build` of a workspace with the repository in `src/` builds lowthrust_ros
alone; naming the subfolder as a further base path builds both:

    colcon build --base-paths src src/<clone>/lowthrust_interfaces

`build_command` finds the workspace from the install (`get_package_prefix`: the install
base holds colcon's `.colcon_install_layout`, the workspace is its parent, as colcon's
default `install/`) and the clone in it the way colcon crawls (folders with COLCON_IGNORE,
AMENT_IGNORE or a leading dot skipped, no descent into a package), and so gives the exact
command for this workspace; the generic one when it cannot tell.
"""

import os
import shlex

from lowthrust_ros import interfaces, PACKAGE

INTERFACES_PACKAGE = 'lowthrust_interfaces'
INSTALL_LAYOUT_FILE = '.colcon_install_layout'
"""The file colcon writes into an install base (isolated or merged layout)."""
IGNORE_FILES = ('COLCON_IGNORE', 'AMENT_IGNORE')
MAX_DEPTH = 4
"""How deep below the workspace root the clone is looked for (src/<clone> is 2)."""
GENERIC_COMMAND = (f'colcon build --base-paths src src/<clone>/{INTERFACES_PACKAGE} (in the '
                   'workspace root, <clone> being the folder of the lowthrust repository)')


def workspace_root(prefix):
    """
    Return the workspace root of an install prefix of lowthrust_ros, or None.

    :param prefix: `get_package_prefix('lowthrust_ros')`: `<ws>/install/lowthrust_ros`
        (isolated layout) or `<ws>/install` (merged).
    """
    for base in (os.path.dirname(prefix), prefix):
        if os.path.isfile(os.path.join(base, INSTALL_LAYOUT_FILE)):
            return os.path.dirname(base)
    return None


def find_clone(root):
    """
    Find the repository in a workspace as colcon's crawl does; return its path or None.

    The repository is the package folder that holds `lowthrust_interfaces/package.xml`.
    """
    for folder, subfolders, files in os.walk(root):
        depth = os.path.relpath(folder, root).count(os.sep) + (folder != root)
        if any(name in files for name in IGNORE_FILES) or depth > MAX_DEPTH:
            subfolders[:] = []
            continue
        if 'package.xml' in files:
            subfolders[:] = []
            if os.path.isfile(os.path.join(folder, INTERFACES_PACKAGE, 'package.xml')):
                return folder
            continue
        subfolders[:] = sorted(name for name in subfolders if not name.startswith('.'))
    return None


def build_command(prefix=None):
    """
    Return the command that builds lowthrust_interfaces and lowthrust_ros in this workspace.

    :param prefix: the install prefix of lowthrust_ros; None: looked up in the ament index.
    :return: `cd <ws> && colcon build --base-paths <src or .> <clone>/lowthrust_interfaces`,
        or GENERIC_COMMAND when the workspace or the clone is not found.
    """
    try:
        if prefix is None:
            from ament_index_python.packages import get_package_prefix
            prefix = get_package_prefix(PACKAGE)
        root = workspace_root(prefix)
        clone = None if root is None else find_clone(root)
    except (LookupError, OSError, ValueError):  # Not installed through colcon.
        clone = None
    if clone is None:
        return GENERIC_COMMAND
    relative = os.path.relpath(clone, root)
    base = 'src' if relative.split(os.sep)[0] == 'src' else '.'
    return (f'cd {shlex.quote(root)} && colcon build --base-paths {base} '
            f'{shlex.quote(os.path.join(relative, INTERFACES_PACKAGE))}')


def missing_interfaces_message(prefix=None):
    """Say, in one line, what the node serves without lowthrust_interfaces and how to fix it."""
    return (f'typed interfaces unavailable: the package {INTERFACES_PACKAGE} is not installed '
            f'({interfaces.MISSING}), so the action and services '
            f'{", ".join(interfaces.TYPED_NAMES)} are not served; the parameters, ~/optimise, '
            '~/cancel, the topics and /diagnostics are (a plain colcon build stops at the '
            "repository's own package.xml). Build both packages with: "
            f'{build_command(prefix)}; then source install/setup.bash and restart the node')
