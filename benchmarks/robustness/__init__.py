"""Bad input: every refusal of the catalogue timed, and large or hostile scenario files."""
