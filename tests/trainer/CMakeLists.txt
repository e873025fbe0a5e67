# (filled in by the issues that build this layer)
kestrel_add_gtest(trainer_packed_weights_writer_test
  SOURCES packed_weights_writer_test.cc
  LIBS kestrel_packed_weights_writer
  LABELS trainer)
