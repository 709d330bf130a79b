"""gonio_fit.cli"""
