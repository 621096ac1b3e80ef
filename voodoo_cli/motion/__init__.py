"""Human motion: BVH motion capture, the project's own motion library, subjects of many sizes."""
