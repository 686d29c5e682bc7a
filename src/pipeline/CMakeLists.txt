facetween_add_module(pipeline
  SOURCES morph_job.cpp scene.cpp
  PUBLIC facetween::landmarks facetween::model facetween::fit facetween::texture facetween::animate
         facetween::render
  PRIVATE facetween::io facetween::morph facetween::export nlohmann_json::nlohmann_json Threads::Threads
          opencv_imgproc)
