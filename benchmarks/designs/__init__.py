"""The designs' behaviour: adaptation under measurement noise, CF-RABC against RABC, and both
tuned."""
