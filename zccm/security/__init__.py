"""A plan as the domain's access policy: access rules and certificates."""
