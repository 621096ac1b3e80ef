# voodoo settings: every parameter with its default. A file given with --config needs only the
# keys it changes. Units: metres, seconds, radians unless a key says otherwise.

recording: {}

frontends: {}

model: {}

tracker: {}

evaluation:
  grace_s: 0.5     # first seconds of a sequence not scored (the tracker initialises there)
  lost_m: 0.20     # a joint further than this from its ground truth is lost in that frame
  recover_s: 2.0   # a loss episode longer than this (or still open at the end) gives class 0
  pck_m: 0.10      # PCK threshold: fraction of joint errors at most this

synth: {}
