"""Test doubles and fixtures shared across test folders."""
