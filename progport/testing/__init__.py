"""Test and benchmark aids (tiny random models, synthetic data, instruction templates); not used by the library."""
