"""The pure numeric core: numbers only, no I/O.

Nothing in this package may import ``can``, ``cantools``, ``yaml`` or
``prometheus_client``; time is always an argument (see tests/core/test_purity.py).
"""
