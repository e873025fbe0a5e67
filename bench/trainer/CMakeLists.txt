# loader_throughput - images/s of the batch loader (decode + rotate + Preprocess) per worker count
add_executable(loader_throughput loader_throughput.cc)
target_link_libraries(loader_throughput PRIVATE kestrel_data CLI11::CLI11 nlohmann_json::nlohmann_json kestrel_warnings)
