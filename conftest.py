collect_ignore = ["src/rabc/__main__.py"]
