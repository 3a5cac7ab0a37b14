- time: '2026-12-16T11:20:00+00:00'
  edit: env_kwargs.action_filter 0.05 -> 0.0
  why: >-
    In action mode posture_offset the env accepted action_filter and ignored it (the
    OffsetFilter wraps the joint-offset modes only), so this run trained without any
    filter.  The env now refuses action_filter > 0 for posture_offset; 0.0 is what the
    run actually did, so it still loads, evaluates and resumes exactly as it trained.
