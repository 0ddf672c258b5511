"""Campaigns: the shipped 1000-run campaign in parallel and serially, and rabc's native CVODES
driver against CasADi's."""
