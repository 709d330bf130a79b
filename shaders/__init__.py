"""gonio_fit.shaders"""
