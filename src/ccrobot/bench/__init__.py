"""Benchmarks: ``ccrobot bench ...`` prints the figures quoted in the README."""
