# Progress of a campaign, published by vsr-campaign about once a second (a remote watcher's
# view of the campaign's progress line).

# The campaign: the absolute path of its folder on the host that runs it.
string campaign
# Runs finished (in its folder, from any session), being run now, and in all of the campaign.
uint32 runs_done
uint32 runs_in_flight
uint32 runs_total
# Learning jobs (robots) finished and in all of the campaign's runs.
uint64 jobs_done
uint64 jobs_total
# Episodes of the campaign's runs so far, and per second of this session (what earlier
# sessions of a resumed campaign learned is not in the rate).
uint64 episodes
float64 episodes_per_s
# Seconds since this session started, and the estimate of seconds left; NaN before the first job.
float64 elapsed
float64 eta
# HMAC-SHA256 with the deployment key (vsr_msgs_py.signing); the last field, always.
uint8[] signature
