"""Benchmarks: tools run as `python -m avvms.bench.<part>`, outside the product packages; they print, never assert."""
