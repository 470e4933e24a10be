"""bedload.dem"""
