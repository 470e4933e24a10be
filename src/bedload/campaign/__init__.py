"""bedload.campaign"""
