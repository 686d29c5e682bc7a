facetween_add_module(pipeline
  SOURCES morph_job.cpp scene.cpp bench.cpp
  PUBLIC facetween::landmarks facetween::model facetween::fit facetween::texture facetween::animate
         facetween::render facetween::morph
  PRIVATE facetween::io facetween::export nlohmann_json::nlohmann_json Threads::Threads
          opencv_imgproc
  INTERNAL facetween::cv_private)
