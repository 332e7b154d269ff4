"""rig/commands"""
