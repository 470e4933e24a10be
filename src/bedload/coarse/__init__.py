"""bedload.coarse"""
