"""Many runs.

Campaigns, the controller comparison, failure margins, gain searches, the sampled-data check.
"""
