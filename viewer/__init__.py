"""gonio_fit.viewer"""
