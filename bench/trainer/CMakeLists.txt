# loader_throughput - images/s of the batch loader (decode + rotate + Preprocess) per worker count
add_executable(loader_throughput loader_throughput.cc)
target_link_libraries(loader_throughput PRIVATE kestrel_data CLI11::CLI11 nlohmann_json::nlohmann_json kestrel_warnings)

# train_speed - optimiser steps per second of the libtorch network on in-memory frames
# (bench/pytorch_train_speed.py runs it beside the same network in PyTorch)
add_executable(train_speed train_speed.cc)
target_link_libraries(train_speed PRIVATE kestrel_train CLI11::CLI11 nlohmann_json::nlohmann_json kestrel_warnings)
target_precompile_headers(train_speed REUSE_FROM kestrel_model)
