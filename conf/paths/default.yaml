root_dir: ${oc.env:PROJECT_ROOT,.}
# Rendered and decoded frame caches, shared by every run and sweep job.
cache_dir: ${oc.env:BAYESDRIVE_CACHE,${paths.root_dir}/.cache}
output_dir: ${hydra:runtime.output_dir}
