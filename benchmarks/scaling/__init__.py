"""How the law, its evaluation and its simulation grow with the order n (the chain plant,
n = 1 … 8, against a naive construction)."""
