# The benchmark is run by hand (python -m benchmarks), never collected by pytest.
collect_ignore_glob = ["*.py"]
