"""The wheel's build step: the data folders ship their data, not the scripts beside it.

``pyproject.toml`` maps ``binsim_loop._hrir_data`` onto ``hrir/`` and ``binsim_loop._scenarios``
onto ``scenarios/``, so that an installed binsim-loop finds its KEMAR sets and its scenarios.
The research scripts that made those files (``hrir/*.py``, ``scenarios/make_speech_like.py``)
are run from a checkout; setuptools would build every ``*.py`` of a package's folder into the
wheel as a module, so this step builds none for the data packages (their data files come
through ``package-data`` as before).
"""

from setuptools.command.build_py import build_py

#: Packages that hold data only; ``tests/test_packaging.py`` checks them against pyproject.toml.
DATA_PACKAGES = ("binsim_loop._hrir_data", "binsim_loop._scenarios")


class DataWithoutScripts(build_py):
    """setuptools' ``build_py``, building no module of the `DATA_PACKAGES`."""

    def find_package_modules(self, package, package_dir):
        """The modules of ``package``: none for a data package."""
        if package in DATA_PACKAGES:
            return []
        return super().find_package_modules(package, package_dir)
