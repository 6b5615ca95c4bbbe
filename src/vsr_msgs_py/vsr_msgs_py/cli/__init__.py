"""The commands of the interface package: vsr-key, vsr-bag and vsr-discovery."""
