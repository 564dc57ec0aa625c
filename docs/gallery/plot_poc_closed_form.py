"""
Proof of concept against its closed form
========================================

placeholder
"""
print(1)
