# The exposure bracket a data set simulates around its original pairs (mestereo.data.ExposureSettings); every
# data config that simulates exposures takes this one node as dataset.exposure and changes only what differs.
# A named condition (mestereo.data.conditions) replaces evs/lighting/stops/response:
#   data.dataset.exposure.condition=spot7_filmic_ev2
evs: [-2.0, 0.0, 2.0]   # exposure values, darkest first; null: the original pair alone
lighting: null          # an illumination preset of mestereo.data.lighting laid on the scene
stops: 6.0              # the lighting's span
response: srgb          # camera response: srgb | gamma | filmic
keep_original: true     # without lighting, the EV 0 slot holds the original pair itself
condition: null
