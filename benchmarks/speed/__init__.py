"""How fast rabc is against its peers (SciPy, python-control), where the integration's
time goes, its memory, the CVODES settings, and what the general plant class costs."""
