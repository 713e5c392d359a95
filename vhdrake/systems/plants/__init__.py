"""Simulated bodies without dynamics: systems that integrate commands into poses."""
