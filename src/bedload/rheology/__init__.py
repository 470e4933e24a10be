"""bedload.rheology"""
