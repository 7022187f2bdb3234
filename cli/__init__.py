"""The ``urdfdyn`` command line (installed as the package ``urdfdyn_cli``).

A thin front end over urdfdyn's public API: ``urdfdyn inverse``, ``urdfdyn info`` and
``urdfdyn validate``; see ``urdfdyn --help``.
"""
