"""bedload.plots"""
