"""bedload.fluid"""
