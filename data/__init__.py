"""gonio_fit.data"""
