"""The thesis application: its algorithms, components and whole experiments."""
