"""bedload.io"""
